"""The figures: one module per figure of the paper's section V and beyond, and their drawing.

Each has ``run(cfg, out[, budget]) -> results`` (computes, writes the CSV) and
``plot(results, out)`` (writes the PNG); ``skytwin.experiments.registry`` names them.
"""
