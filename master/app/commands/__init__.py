"""The subcommands of ``semiactive-ftc``, one module each: ``register(sub)`` adds its
arguments to the parser, ``run(args)`` does the work and returns the exit status."""

from . import (
    build,
    convergence,
    cross_check,
    describe,
    docs,
    export_ssp,
    host_env,
    order,
    plot,
    run,
    simulate,
    sweep,
    synthesize,
)

# in the order of ``semiactive-ftc --help``
COMMANDS = (build, synthesize, run, describe, order, export_ssp, sweep, simulate, cross_check,
            host_env, convergence, docs, plot)
