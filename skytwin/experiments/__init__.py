"""One module per figure of the paper's section V: ``run(cfg, out)`` and ``plot(results, out)``."""
