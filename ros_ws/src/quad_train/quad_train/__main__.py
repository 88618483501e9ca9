import sys

from quad_train.cli import main

sys.exit(main())
