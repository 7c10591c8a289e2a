from footnav.cli import main

raise SystemExit(main())
