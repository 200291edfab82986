"""Dynamixel Protocol 2.0: the packet codec, the XM430 control table and the bus client."""
