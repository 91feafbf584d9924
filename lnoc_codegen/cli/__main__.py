import sys

from lnoc_codegen.cli import main

sys.exit(main())
