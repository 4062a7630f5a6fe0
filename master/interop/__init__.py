"""File formats and other hosts: SSP 1.0 archives, libcosim, Ecos, FMI cross-check."""
