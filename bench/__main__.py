from bench.cli import main

if __name__ == "__main__":  # guarded: dataset workers are spawned and re-import __main__
    raise SystemExit(main())
