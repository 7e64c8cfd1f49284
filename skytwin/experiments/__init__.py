"""The experiments behind the figures, tables and checks, in four rooms.

``figures/`` (one module per figure: ``run(cfg, out)`` and ``plot(results, out)``, named by
``registry``), ``tables/`` (the Markdown tables and the generated blocks of the pages),
``statistics/`` (statistics over training runs and the logs they read) and
``diagnostics/`` (what a method does, evaluations flown again, the reference checked);
``common`` (budgets, sweeps, the shared flying), ``registry`` and ``retrain`` sit here.
"""
