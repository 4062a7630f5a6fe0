"""Front-ends: the ``semiactive-ftc`` command line, figures and studies."""
