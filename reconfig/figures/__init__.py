"""Figures drawn from scenes and plans (matplotlib, no global backend): the drawing helpers
both worlds use, convergence, forces and sweep figures."""
