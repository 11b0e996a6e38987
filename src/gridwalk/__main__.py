from gridwalk.cli import main

raise SystemExit(main())
