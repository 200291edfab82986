"""Wire-level device emulators on pseudo-terminals: a Dynamixel Protocol 2.0 chain and the Arduino FSR/IMU board."""
