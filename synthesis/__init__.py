"""Synthesis of the LPV/H-inf FTC controller and of the fault estimator (paper sections 3-4)."""

from .pipeline import build_artifact, main_synthesize, summary, synthesize

__all__ = ["build_artifact", "main_synthesize", "summary", "synthesize"]
