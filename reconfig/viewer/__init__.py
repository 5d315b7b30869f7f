"""The plan viewer: a plan and its scene as one self-contained HTML page (plotly.js
embedded: it opens offline by double-click), in 3D with orbit, pan and zoom, a timeline
slider, play/pause and step keys (``reconfig view PLAN -o plan.html``).

Its geometry comes from the same functions ``reconfig animate`` uses, on the same plan
steps (:mod:`reconfig.viewer.plan_view`); planar plans lie on the floor, ``z = 0``.
"""

from reconfig.viewer.page import DATA_ID, DIV_ID, page_html, write_plan_page
from reconfig.viewer.plan_view import PlanView, plan_view

__all__ = ["DATA_ID", "DIV_ID", "PlanView", "page_html", "plan_view", "write_plan_page"]
