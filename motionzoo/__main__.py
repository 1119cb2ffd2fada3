from motionzoo.cli import main

raise SystemExit(main())
