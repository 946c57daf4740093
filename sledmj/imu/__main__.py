"""``python -m sledmj.imu {train,predict,evaluate,delay}``: see :mod:`sledmj.cli.imu`."""

from sledmj.cli.imu import main

if __name__ == "__main__":
    raise SystemExit(main())
