"""Robust Monte Carlo Model Predictive Control (RMCMPC) and its baselines.

This package knows nothing of FMUs: it holds the prediction models, the
controllers and the shared controller interface (:mod:`rmcmpc.interface`).
"""
