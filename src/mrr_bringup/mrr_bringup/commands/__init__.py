"""Sub-commands of the mrr tool, one module each (see mrr_bringup.cli)."""
