"""Evaluation of suspension runs, shared by the master and the synthesis (numpy only)."""
