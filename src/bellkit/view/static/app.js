// bellkit view: draws what the JSON API computes. No number shown here is computed in the page:
// Q, V, greedy policies, visits and curves all come from /api/plan, /api/learn and /api/bandit.
"use strict";

const $ = (id) => document.getElementById(id);
const ARROWS = { N: "\u2191", S: "\u2193", E: "\u2192", W: "\u2190" };
const COLOURS = ["#2458b3", "#c2410c", "#15803d", "#7e22ce", "#b91c1c", "#0e7490", "#a16207", "#4b5563"];

const state = {
  models: [],          // GET /api/models
  model: null,         // name
  rewards: null,       // R[s][a] with the user's edits, or null (the model's own)
  edited: new Set(),   // states whose rewards were edited
  plan: null,          // last /api/plan answer
  t: 0,                // shown iterate
  atEnd: false,        // following the converged plan
  selected: null,      // state whose rewards are being edited
  timer: null,
  learn: null,         // last /api/learn answer
  frame: 0,
  frameTimer: null,
  planSeq: 0,
};

// ------------------------------------------------------------------ helpers
function fmt(x, digits = 4) {
  if (x === null || x === undefined) return "-";
  const r = Number(x.toFixed(digits));
  return Object.is(r, -0) ? "0" : String(r);
}

function showError(message) {
  const box = $("error");
  box.textContent = message;
  box.hidden = !message;
}

async function api(path, body) {
  const options = body === undefined ? {} : {
    method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(body),
  };
  let response = await fetch(path, options);
  for (let retry = 0; response.status === 503 && response.headers.get("Retry-After") && retry < 5; retry++) {
    // the server is busy with other requests: wait as it asks, then try again
    const wait = Math.min(Number(response.headers.get("Retry-After")) || 1, 5);
    await new Promise((done) => setTimeout(done, wait * 1000));
    response = await fetch(path, options);
  }
  const data = await response.json();
  if (!response.ok) {
    const where = data.field ? ` (field ${data.field})` : "";
    throw new Error(`${data.error}${where}`);
  }
  return data;
}

function colour(v, lo, hi) {
  if (v === null || !isFinite(v)) return "#e5e7eb";
  const f = hi > lo ? (v - lo) / (hi - lo) : 0.5;
  // from pale red (low) through white to green (high)
  const mix = (a, b, u) => Math.round(a + (b - a) * u);
  if (f < 0.5) {
    const u = f / 0.5;
    return `rgb(${mix(244, 250, u)},${mix(178, 250, u)},${mix(170, 250, u)})`;
  }
  const u = (f - 0.5) / 0.5;
  return `rgb(${mix(250, 110, u)},${mix(250, 196, u)},${mix(250, 126, u)})`;
}

function finiteRange(values) {
  const xs = values.filter((v) => v !== null && isFinite(v));
  return xs.length ? [Math.min(...xs), Math.max(...xs)] : [0, 1];
}

// ------------------------------------------------------------------ the board (cells)
function drawBoard(container, model, view) {
  // model: an API answer (states, actions, layout, terminal); view: {V, policy, Q, visits}
  const lay = model.layout;
  container.innerHTML = "";
  container.dataset.model = model.model;
  container.style.gridTemplateColumns = `repeat(${lay.cols}, auto)`;
  container.classList.toggle("small", lay.cols > 8 && lay.cols <= 14);
  container.classList.toggle("tiny", lay.cols > 14);
  const [lo, hi] = finiteRange(view.V);
  model.states.forEach((label, s) => {
    const cell = document.createElement("div");
    cell.className = "cell";
    cell.dataset.state = String(s);
    cell.dataset.label = label;
    cell.tabIndex = 0;
    cell.setAttribute("role", "button");
    const [row, col] = lay.cells[s];
    cell.style.gridRow = String(row + 1);
    cell.style.gridColumn = String(col + 1);
    cell.style.background = colour(view.V[s], lo, hi);
    const mark = lay.marks[s];
    if (mark) cell.classList.add(`mark-${mark}`);
    if (model.terminal[s]) cell.classList.add("terminal");
    if (state.edited.has(s)) cell.classList.add("edited");
    if (state.selected === s && container.id === "plan-board") cell.classList.add("selected");
    const action = view.policy[s];
    const a = action === null ? -1 : model.actions.indexOf(action);
    const arrow = a >= 0 && lay.arrows && lay.arrows[a] ? ARROWS[lay.arrows[a]] : (action === null ? "" : action);
    cell.innerHTML =
      `<span class="label">${label}</span><span class="mark">${mark && mark !== "start" ? mark : ""}</span>` +
      `<span class="arrow">${model.terminal[s] ? "&#x25A0;" : arrow}</span><span class="value">${fmt(view.V[s], 2)}</span>` +
      (view.visits ? `<span class="visits" title="visits">${view.visits[s].reduce((x, y) => x + y, 0)}</span>` : "");
    const qs = model.actions.map((name, j) => `Q(${label}, ${name}) = ${fmt(view.Q[s][j])}`);
    cell.title = [`state ${label}: V = ${fmt(view.V[s])}`, ...qs].join("\n");
    cell.setAttribute("aria-label", `state ${label}, V ${fmt(view.V[s], 2)}, policy ${action ?? "end"}`);
    container.appendChild(cell);
  });
}

// ------------------------------------------------------------------ tables
function qTable(table, model, Q, V, policy, visits, previous) {
  const wide = model.states.length <= 12;  // the lecture's layout: one column per state
  let html = "";
  const cell = (s, j) => {
    const text = fmt(Q[s][j]);
    let mark = policy[s] !== null && model.actions[j] === policy[s] ? " best" : "";
    if (previous && previous[s][j] !== Q[s][j]) mark += " changed";
    return `<td class="q${mark}" data-state="${s}" data-action="${j}">${text}${visits ? ` <small>(${visits[s][j]})</small>` : ""}</td>`;
  };
  if (wide) {
    html += "<thead><tr><th>s</th>" + model.states.map((l) => `<th>${l}</th>`).join("") + "</tr></thead><tbody>";
    model.actions.forEach((name, j) => {
      html += `<tr data-action="${name}"><th>Q(s, ${name})</th>` + model.states.map((_, s) => cell(s, j)).join("") + "</tr>";
    });
    html += "<tr><th>V(s)</th>" + V.map((v) => `<td>${fmt(v)}</td>`).join("") + "</tr>";
    html += "<tr><th>greedy</th>" + policy.map((p) => `<td>${p ?? "(end)"}</td>`).join("") + "</tr></tbody>";
  } else {
    html += "<thead><tr><th>s</th>" + model.actions.map((a) => `<th>${a}</th>`).join("") + "<th>V(s)</th><th>greedy</th></tr></thead><tbody>";
    model.states.forEach((l, s) => {
      html += `<tr><th>${l}</th>` + model.actions.map((_, j) => cell(s, j)).join("") + `<td>${fmt(V[s])}</td><td>${policy[s] ?? "(end)"}</td></tr>`;
    });
    html += "</tbody>";
  }
  table.innerHTML = html;
}

// ------------------------------------------------------------------ planning
function iterates() {
  // what step/play walk through: Q^0 .. Q^H (and the converged plan when the history stops short)
  const p = state.plan;
  if (!p || !p.history) return 1;
  return p.history.length + (p.history_complete ? 0 : 1);
}

function shownPlan() {
  const p = state.plan;
  if (!p.history || state.t >= p.history.length) {
    return { Q: p.Q, V: p.V, policy: p.policy, iteration: p.iterations };
  }
  const t = state.t;
  const policy = p.history_policy[t].map((a, s) => (p.terminal[s] ? null : p.actions[a]));
  return { Q: p.history[t], V: p.history_V[t], policy, iteration: t };
}

function renderPlan() {
  const p = state.plan;
  if (!p) return;
  const n = iterates();
  if (state.atEnd) state.t = n - 1;
  state.t = Math.max(0, Math.min(state.t, n - 1));
  const view = shownPlan();
  drawBoard($("plan-board"), p, view);
  qTable($("q-table"), p, view.Q, view.V, view.policy, null);
  const recorded = Boolean(p.history);
  $("iteration").textContent = String(view.iteration);
  $("q-caption").innerHTML = recorded
    ? `Q<sup>${view.iteration}</sup>` + (view.iteration === 0 ? " = 0" : ` after ${view.iteration} backup${view.iteration === 1 ? "" : "s"}`)
    : `Q from ${p.method.replace(/_/g, " ")}`;
  const bound = p.error_bound === null ? "" : `, |V - V*| <= ${p.error_bound.toPrecision(2)}`;
  $("plan-summary").textContent = `${p.method.replace(/_/g, " ")}: ${p.converged ? "converged" : "NOT converged"} after ${p.iterations} iterations${bound}`;
  for (const id of ["step", "back", "play", "reset", "converge"]) $(id).disabled = !recorded;
  $("step").disabled = !recorded || state.t >= n - 1;
  $("back").disabled = !recorded || state.t === 0;
  $("reset-rewards").disabled = state.rewards === null;
  if (state.selected !== null) openEditor(state.selected);
}

function planBody() {
  const body = { model: state.model, gamma: Number($("gamma-value").value), method: $("method").value };
  if (body.method === "value_iteration") body.record = true;
  const entry = state.models.find((m) => m.name === state.model);
  if (entry && entry.slip !== null) body.slip = Number($("slip").value);
  if (state.rewards) body.rewards = state.rewards;
  return body;
}

async function replan() {
  const seq = ++state.planSeq;
  try {
    const answer = await api("/api/plan", planBody());
    if (seq !== state.planSeq) return;  // a newer request is on its way
    state.plan = answer;
    showError("");
    renderPlan();
  } catch (err) {
    if (seq === state.planSeq) showError(err.message);
  }
}

let replanTimer = null;
function replanSoon() {
  clearTimeout(replanTimer);
  replanTimer = setTimeout(replan, 120);
}

function step(delta) {
  pause();
  state.atEnd = false;
  state.t = Math.max(0, Math.min(state.t + delta, iterates() - 1));
  renderPlan();
}

function play() {
  pause();
  if (state.t >= iterates() - 1) state.t = 0;
  state.atEnd = false;
  state.timer = setInterval(() => {
    if (state.t >= iterates() - 1) { pause(); return; }
    state.t += 1;
    renderPlan();
  }, 350);
}

function pause() {
  if (state.timer) clearInterval(state.timer);
  state.timer = null;
}

// ------------------------------------------------------------------ editing rewards
function openEditor(s) {
  const p = state.plan;
  state.selected = s;
  const R = state.rewards || p.R;
  $("reward-title").textContent = `Rewards R(${p.states[s]}, a)`;
  $("reward-inputs").innerHTML = p.actions.map((a, j) => {
    const allowed = !p.allowed || p.allowed[s][j];
    return `<label>${a} <input type="number" step="any" data-testid="reward-input-${a}" data-action="${j}" ` +
      `value="${R[s][j] ?? 0}" ${allowed ? "" : "disabled"}></label>`;
  }).join("");
  $("reward-editor").hidden = false;
}

function applyRewards() {
  const p = state.plan;
  const s = state.selected;
  if (s === null) return;
  const R = (state.rewards || p.R).map((row) => row.slice());
  for (const input of $("reward-inputs").querySelectorAll("input")) {
    if (input.disabled) continue;
    const x = Number(input.value);
    if (input.value.trim() === "" || !isFinite(x)) { showError(`R(${p.states[s]}, ${p.actions[input.dataset.action]}) must be a number`); return; }
    R[s][Number(input.dataset.action)] = x;
  }
  state.rewards = R;
  state.edited.add(s);
  replan();
}

function closeEditor() {
  state.selected = null;
  $("reward-editor").hidden = true;
  renderPlan();
}

// ------------------------------------------------------------------ learning
function learnBody() {
  const body = planBody();
  delete body.method;
  delete body.record;
  Object.assign(body, {
    algorithm: $("algorithm").value,
    alpha: $("alpha").value.trim(),
    epsilon: $("epsilon").value.trim(),
    steps: Number($("learn-steps").value),
    frames: Number($("learn-frames").value),
    seed: Number($("learn-seed").value),
  });
  const limit = $("learn-limit").value.trim();
  if (limit) body.max_episode_steps = Number(limit);
  return body;
}

async function runLearn() {
  pauseFrames();
  $("learn-run").disabled = true;
  $("learn-summary").textContent = "learning...";
  try {
    state.learn = await api("/api/learn", learnBody());
    state.frame = 0;
    const slider = $("frame");
    slider.max = String(state.learn.frames.length - 1);
    slider.value = "0";
    showError("");
    renderFrame();
  } catch (err) {
    showError(err.message);
    $("learn-summary").textContent = "";
  } finally {
    $("learn-run").disabled = false;
  }
}

function renderFrame() {
  const L = state.learn;
  if (!L) return;
  const f = L.frames[state.frame];
  drawBoard($("learn-board"), L, f);
  const before = state.frame > 0 ? L.frames[state.frame - 1].Q : null;
  qTable($("learn-table"), L, f.Q, f.V, f.policy, f.visits, before);
  $("frame").value = String(state.frame);
  $("learn-step").textContent = `${f.step} of ${L.steps}`;
  const err = f.q_error === null ? "" : `||Q - Q*|| = ${fmt(f.q_error, 3)}`;
  const val = f.greedy_value === null ? "" : `, greedy policy's value ${fmt(f.greedy_value, 3)}`;
  $("learn-summary").textContent = `${L.algorithm.replace(/_/g, " ")}, ${L.episodes} episodes, ${L.backend} driver. ${err}${val}`;
}

function playFrames() {
  pauseFrames();
  const L = state.learn;
  if (!L) return;
  if (state.frame >= L.frames.length - 1) state.frame = 0;
  state.frameTimer = setInterval(() => {
    if (state.frame >= L.frames.length - 1) { pauseFrames(); return; }
    state.frame += 1;
    renderFrame();
  }, 200);
}

function pauseFrames() {
  if (state.frameTimer) clearInterval(state.frameTimer);
  state.frameTimer = null;
}

async function lecturePreset() {
  // The notes' story: alpha = 1, gamma = 0.9, a robot that always obeys, exploring at random,
  // put back at 0 every 20 steps: the reward for left is found at once, Q(4, right) = 100 later,
  // and it creeps back along the line one visit at a time.
  if (state.model !== "robot-line") {
    $("model").value = "robot-line";
    await selectModel("robot-line");
  }
  setGamma(0.9);
  $("slip").value = "0";
  $("slip-value").textContent = "0";
  await replan();
  $("algorithm").value = "q_learning";
  $("alpha").value = "1";
  $("epsilon").value = "1";
  $("learn-steps").value = "200";
  $("learn-frames").value = "200";
  $("learn-seed").value = "1";
  $("learn-limit").value = "20";
  await runLearn();
}

// ------------------------------------------------------------------ bandits
async function runBandit() {
  const body = {
    problem: $("bandit-problem").value,
    policies: $("bandit-policies").value.split(",").map((x) => x.trim()).filter(Boolean),
    runs: Number($("bandit-runs").value),
    steps: Number($("bandit-steps").value),
    seed: Number($("bandit-seed").value),
  };
  const means = $("bandit-means").value.trim();
  if (means) body.means = means.split(",").map(Number);
  $("bandit-run").disabled = true;
  try {
    const data = await api("/api/bandit", body);
    showError("");
    chart($("chart-reward"), data.step, data.curves.map((c) => c.average_reward));
    chart($("chart-optimal"), data.step, data.curves.map((c) => c.optimal_percent), [0, 100]);
    $("bandit-legend").innerHTML = data.curves.map((c, i) => `<span style="--c:${COLOURS[i % COLOURS.length]}">${c.policy}</span>`).join("");
  } catch (err) {
    showError(err.message);
  } finally {
    $("bandit-run").disabled = false;
  }
}

function chart(svg, xs, series, yRange) {
  const W = 480, H = 260, L = 46, B = 26, T = 10, Rm = 10;
  const all = series.flat().filter((v) => v !== null);
  let [lo, hi] = yRange || [Math.min(...all), Math.max(...all)];
  if (hi === lo) hi = lo + 1;
  const x0 = xs[0], x1 = xs[xs.length - 1] > x0 ? xs[xs.length - 1] : x0 + 1;
  const px = (x) => L + ((x - x0) / (x1 - x0)) * (W - L - Rm);
  const py = (y) => H - B - ((y - lo) / (hi - lo)) * (H - B - T);
  let out = `<line x1="${L}" y1="${H - B}" x2="${W - Rm}" y2="${H - B}" stroke="#888"/>` +
    `<line x1="${L}" y1="${T}" x2="${L}" y2="${H - B}" stroke="#888"/>`;
  for (const y of [lo, (lo + hi) / 2, hi]) {
    out += `<text x="${L - 4}" y="${py(y) + 4}" font-size="11" text-anchor="end">${fmt(y, 2)}</text>`;
  }
  out += `<text x="${L}" y="${H - 8}" font-size="11">${x0}</text><text x="${W - Rm}" y="${H - 8}" font-size="11" text-anchor="end">${xs[xs.length - 1]} steps</text>`;
  series.forEach((ys, i) => {
    const pts = ys.map((y, j) => `${px(xs[j]).toFixed(1)},${py(y).toFixed(1)}`).join(" ");
    out += `<polyline fill="none" stroke="${COLOURS[i % COLOURS.length]}" stroke-width="1.4" points="${pts}"/>`;
  });
  svg.innerHTML = out;
}

// ------------------------------------------------------------------ set-up
function setGamma(g) {
  $("gamma").value = String(g);
  $("gamma-value").value = String(g);
}

async function selectModel(name) {
  pause();
  state.model = name;
  state.rewards = null;
  state.edited = new Set();
  state.selected = null;
  state.t = 0;
  state.atEnd = false;
  $("reward-editor").hidden = true;
  pauseFrames();
  state.learn = null;  // frames belong to the model they were learned on
  for (const id of ["learn-board", "learn-table"]) $(id).innerHTML = "";
  $("learn-step").textContent = "-";
  $("learn-summary").textContent = "";
  const entry = state.models.find((m) => m.name === name);
  $("model-title").textContent = entry ? entry.title : name;
  if (entry) setGamma(entry.gamma);
  const hasSlip = entry && entry.slip !== null;
  $("slip").disabled = !hasSlip;
  $("slip").value = hasSlip ? String(entry.slip) : "0";
  $("slip-value").textContent = hasSlip ? fmt(entry.slip, 3) : "none";
  await replan();
}

function bind() {
  $("model").addEventListener("change", (e) => selectModel(e.target.value));
  $("method").addEventListener("change", () => { state.t = 0; state.atEnd = $("method").value !== "value_iteration"; replan(); });
  $("gamma").addEventListener("input", (e) => { $("gamma-value").value = e.target.value; replanSoon(); });
  $("gamma-value").addEventListener("change", (e) => { $("gamma").value = e.target.value; replanSoon(); });
  $("slip").addEventListener("input", (e) => { $("slip-value").textContent = e.target.value; replanSoon(); });
  $("step").addEventListener("click", () => step(1));
  $("back").addEventListener("click", () => step(-1));
  $("play").addEventListener("click", play);
  $("pause").addEventListener("click", pause);
  $("reset").addEventListener("click", () => { pause(); state.t = 0; state.atEnd = false; renderPlan(); });
  $("converge").addEventListener("click", () => { pause(); state.atEnd = true; renderPlan(); });
  $("reset-rewards").addEventListener("click", () => { state.rewards = null; state.edited = new Set(); replan(); });
  $("reward-apply").addEventListener("click", applyRewards);
  $("reward-close").addEventListener("click", closeEditor);
  const board = $("plan-board");
  const pick = (target) => {
    const cell = target.closest(".cell");
    if (cell) { openEditor(Number(cell.dataset.state)); renderPlan(); }
  };
  board.addEventListener("click", (e) => pick(e.target));
  board.addEventListener("keydown", (e) => {
    if (e.key === "Enter" || e.key === " ") { e.preventDefault(); pick(e.target); }
  });
  $("learn-run").addEventListener("click", runLearn);
  $("preset-lecture").addEventListener("click", lecturePreset);
  $("frame").addEventListener("input", (e) => { pauseFrames(); state.frame = Number(e.target.value); renderFrame(); });
  $("frame-back").addEventListener("click", () => { pauseFrames(); state.frame = Math.max(0, state.frame - 1); renderFrame(); });
  $("frame-next").addEventListener("click", () => {
    pauseFrames();
    if (state.learn) state.frame = Math.min(state.learn.frames.length - 1, state.frame + 1);
    renderFrame();
  });
  $("frame-play").addEventListener("click", playFrames);
  $("frame-pause").addEventListener("click", pauseFrames);
  $("bandit-run").addEventListener("click", runBandit);
  document.addEventListener("keydown", (e) => {
    const tag = (e.target.tagName || "").toLowerCase();
    if (["input", "select", "textarea", "button"].includes(tag) || e.target.classList.contains("cell")) return;
    const keys = { ArrowRight: () => step(1), ArrowLeft: () => step(-1), Home: () => $("reset").click(), End: () => $("converge").click() };
    if (keys[e.key]) { e.preventDefault(); keys[e.key](); }
    if (e.key === " ") { e.preventDefault(); (state.timer ? pause : play)(); }
  });
}

async function start() {
  bind();
  try {
    const data = await api("/api/models");
    state.models = data.models;
    $("model").innerHTML = data.models.map((m) => `<option value="${m.name}">${m.name}</option>`).join("");
    $("method").innerHTML = data.methods.map((m) => `<option value="${m}">${m.replace(/_/g, " ")}</option>`).join("");
    const wanted = new URLSearchParams(location.search).get("model") || data.initial;
    if (!state.models.some((m) => m.name === wanted)) {
      const option = document.createElement("option");
      option.value = option.textContent = wanted;
      $("model").appendChild(option);
    }
    $("model").value = wanted;
    await selectModel(wanted);
  } catch (err) {
    showError(err.message);
  }
}

start();
