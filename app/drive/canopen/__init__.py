"""CiA 402 over CANopen: the winch drives' object dictionary (an EDS in this folder), a drive
twin that runs the simulator as CANopen slaves, and a master that implements the Drive
protocol on the bus (see docs/drive.md, "CANopen")."""
