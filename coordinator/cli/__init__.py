"""The ``vlpnet`` command line: the entry point, shared arguments, one module per verb.

A thin layer over the library: it parses arguments, calls library functions, and maps their
typed errors (``coordinator.errors``) to one line and an exit code."""
