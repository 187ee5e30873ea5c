import sys

from jaxswarm.run import main

sys.exit(main())
