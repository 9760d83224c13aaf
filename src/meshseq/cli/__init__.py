"""The ``meshseq`` command line.  It holds no algorithm: every command calls the library."""
