"""The explorer in headless Chromium, as a student would use it (screenshots in ``test-artifacts/``)."""

import pytest

from tests.browser import ARTIFACTS, chrome, console_errors, needs_chromium

pytestmark = [needs_chromium, pytest.mark.xdist_group("view-page")]

LECTURE_Q2_LEFT = ["0.009", "1", "0.891", "0", "0.9", "0", "89.1"]
LECTURE_Q2_RIGHT = ["0.891", "0", "0.009", "0", "89.1", "100", "0.9"]


@pytest.fixture(scope="module")
def page(server):
    from selenium.common.exceptions import StaleElementReferenceException
    from selenium.webdriver.support.ui import WebDriverWait

    with chrome(1400, 1800) as driver:
        driver.get(server.url)
        # the page redraws its board after every answer: an element found just before a redraw
        # is stale when read, so a wait tries again instead of failing (seen under load in CI)
        wait = WebDriverWait(driver, 30, ignored_exceptions=(StaleElementReferenceException,))
        wait.until(lambda d: len(d.find_elements("css selector", "#plan-board [data-state]")) > 0)
        yield driver, wait


def shot(driver, name):
    ARTIFACTS.mkdir(exist_ok=True)
    driver.save_screenshot(str(ARTIFACTS / name))


def q_row(driver, action):
    cells = driver.find_elements("css selector", f"#q-table tr[data-action='{action}'] td")
    return [c.text for c in cells]


def click(driver, testid):
    driver.find_element("css selector", f"[data-testid='{testid}']").click()


def text(driver, testid):
    return driver.find_element("css selector", f"[data-testid='{testid}']").text


def test_robot_line_is_drawn_as_seven_cells(page):
    driver, _ = page
    cells = driver.find_elements("css selector", "#plan-board [data-state]")
    assert [c.get_attribute("data-label") for c in cells] == ["-1", "0", "1", "2", "3", "4", "5"]
    assert text(driver, "iteration") == "0"
    assert q_row(driver, "left") == ["0"] * 7
    assert console_errors(driver) == []
    shot(driver, "view-start.png")


def test_two_steps_show_the_lectures_q2(page):
    driver, wait = page
    click(driver, "reset")
    click(driver, "step")
    wait.until(lambda d: text(d, "iteration") == "1")
    assert q_row(driver, "right") == ["0", "0", "0", "0", "0", "100", "0"]
    click(driver, "step")
    wait.until(lambda d: text(d, "iteration") == "2")
    assert q_row(driver, "left") == LECTURE_Q2_LEFT
    assert q_row(driver, "right") == LECTURE_Q2_RIGHT
    # Q values on hover: the cell's title carries them (state 3: Q(3, right) = 89.1)
    cell = driver.find_element("css selector", "#plan-board [data-state='4']")
    assert "Q(3, right) = 89.1" in cell.get_attribute("title")
    assert console_errors(driver) == []
    shot(driver, "view-iteration-2.png")


def test_converged_plan_and_a_gamma_change_replans(page):
    driver, wait = page
    click(driver, "converge")
    wait.until(lambda d: text(d, "iteration") == "175")
    before = driver.find_element("css selector", "#plan-board [data-state='1'] .value").text
    assert before == "341.18"  # V*(0) at gamma = 0.9, as bellkit solve prints it
    gamma = driver.find_element("css selector", "[data-testid='gamma-value']")
    gamma.clear()
    gamma.send_keys("0.5\n")
    wait.until(lambda d: d.find_element("css selector", "#plan-board [data-state='1'] .value").text != before)
    after = driver.find_element("css selector", "#plan-board [data-state='1'] .value").text
    assert float(after) < float(before)
    assert "converged" in text(driver, "plan-summary")
    assert console_errors(driver) == []
    shot(driver, "view-gamma-0.5.png")
    gamma.clear()
    gamma.send_keys("0.9\n")
    wait.until(lambda d: d.find_element("css selector", "#plan-board [data-state='1'] .value").text == before)


def test_editing_a_reward_changes_the_policy(page):
    driver, wait = page
    click(driver, "converge")
    arrow = "#plan-board [data-state='4'] .arrow"
    assert driver.find_element("css selector", arrow).text == "\u2192"
    driver.find_element("css selector", "#plan-board [data-state='5']").click()  # state 4
    box = driver.find_element("css selector", "[data-testid='reward-input-right']")
    assert box.get_attribute("value") == "100"
    box.clear()
    box.send_keys("0")
    click(driver, "reward-apply")
    wait.until(lambda d: d.find_element("css selector", arrow).text == "\u2190")
    assert "edited" in driver.find_element("css selector", "#plan-board [data-state='5']").get_attribute(
        "class"
    )
    shot(driver, "view-reward-edited.png")
    click(driver, "reset-rewards")
    wait.until(lambda d: d.find_element("css selector", arrow).text == "\u2192")
    assert console_errors(driver) == []


def test_lecture_q_learning_preset_plays_frames(page):
    driver, wait = page
    click(driver, "preset-lecture")
    wait.until(lambda d: text(d, "learn-step").startswith("1 of"))
    cells = driver.find_elements("css selector", "#learn-board [data-state]")
    assert len(cells) == 7
    slider = driver.find_element("css selector", "[data-testid='frame']")
    last = int(slider.get_attribute("max"))
    driver.execute_script(
        "arguments[0].value = arguments[1]; arguments[0].dispatchEvent(new Event('input'))", slider, last
    )
    wait.until(lambda d: text(d, "learn-step") == "200 of 200")
    visits = sum(int(c.find_element("css selector", ".visits").text) for c in cells_now(driver))
    assert visits == 200  # one visit per step, counted by the learner
    assert console_errors(driver) == []
    shot(driver, "view-q-learning.png")


def cells_now(driver):
    return driver.find_elements("css selector", "#learn-board [data-state]")


def test_bandit_curves_are_drawn(page):
    driver, wait = page
    click(driver, "bandit-run")
    wait.until(lambda d: len(d.find_elements("css selector", "[data-testid='chart-optimal'] polyline")) == 3)
    assert text(driver, "bandit-legend").split() == ["greedy", "eps:0.1", "eps:0.01"]
    assert console_errors(driver) == []
    driver.execute_script("document.getElementById('bandit-section').scrollIntoView()")
    shot(driver, "view-bandits.png")


def test_a_bad_value_is_shown_not_thrown(page):
    driver, wait = page
    alpha = driver.find_element("css selector", "[data-testid='alpha']")
    alpha.clear()
    alpha.send_keys("2")
    click(driver, "learn-run")
    wait.until(lambda d: d.find_element("css selector", "[data-testid='error']").is_displayed())
    assert "alpha" in text(driver, "error")
    alpha.clear()
    alpha.send_keys("0.1")
    # Chromium logs the 400 answer itself; the page logs nothing and throws nothing
    errors = console_errors(driver)
    assert all(
        e["source"] == "network" and "/api/learn" in e["message"] and "400" in e["message"] for e in errors
    )
    assert len(errors) == 1


def test_every_model_of_the_menu_draws(page):
    from selenium.webdriver.support.ui import Select

    driver, wait = page
    menu = Select(driver.find_element("css selector", "[data-testid='model']"))
    names = [o.get_attribute("value") for o in menu.options]
    assert {
        "robot-line",
        "gridworld-5x5",
        "gridworld-4x4",
        "gambler",
        "FrozenLake-v1",
        "CliffWalking-v1",
    } <= set(names)
    sizes = {}
    for name in names:
        menu.select_by_value(name)
        wait.until(lambda d, n=name: d.find_element("css selector", "#model-title").text and _board_for(d, n))
        sizes[name] = len(driver.find_elements("css selector", "#plan-board [data-state]"))
        if name == "FrozenLake-v1":
            shot(driver, "view-frozenlake.png")
    assert sizes["gridworld-5x5"] == 25 and sizes["FrozenLake-v1"] == 16 and sizes["CliffWalking-v1"] == 48
    assert console_errors(driver) == []
    menu.select_by_value("robot-line")


def _board_for(driver, name):
    return driver.find_element("css selector", "#plan-board").get_attribute("data-model") == name
