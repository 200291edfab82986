"""The FSR/IMU serial bridge: the Arduino line protocol, the S1.4-S1.5 conversion and the serial reader."""
