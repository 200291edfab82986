"""Hardware side: Dynamixel bus node, FSR/IMU serial bridge, MuJoCo mock hardware, and their device emulators."""
