"""Metrics, figures and reports drawn from run folders."""
