"""``bellkit view``: the lecture as an interactive explorer in the browser.

:mod:`bellkit.view.api` computes every number (planners, learners, bandits) and
:mod:`bellkit.view.server` serves it with the page in ``static/`` (Starlette and uvicorn, the
``view`` extra). The page only draws what the API returns.
"""
