"""Synthesis of the LPV/H-inf FTC controller and of the fault estimator (paper sections 3-4).

Package API::

    from synthesis import synthesize
    summary = synthesize(Path("results/synthesis/artifact.json"))  # designs and checks

``build_artifact`` returns the artifact without writing it, ``summary`` its certified
figures, ``main_synthesize`` is ``semiactive-ftc synthesize``. The committed artifact's
designs: ``synthesis.artifact.load()`` (:class:`fmus.core.design.Design`); the closed loop
without FMUs: ``synthesis.closed_loop.simulate``.
"""

__all__ = ["build_artifact", "main_synthesize", "summary", "synthesize"]


def __getattr__(name: str):
    # the solvers (cvxpy, CLARABEL, python-control) are imported only when the synthesis
    # runs: reading the artifact or running the reference loop needs none of them
    if name in __all__:
        from . import pipeline

        return getattr(pipeline, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
