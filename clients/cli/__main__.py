"""``python -m axiscal.clients.cli``: the ``axiscal`` command where no console script was
installed (the fallback of tests/support/net.axiscal_cmd and benchmarks/_common.axiscal_cmd)."""

from . import main

main()
