"""Sub-commands of the ``seds-drake`` command line, one module each."""
