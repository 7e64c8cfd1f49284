"""Statistics over training runs (IQM, bootstrap intervals, probability of improvement)
and the training logs they read.
"""
