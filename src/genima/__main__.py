from genima.cli import main

raise SystemExit(main())
