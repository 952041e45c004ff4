"""What the tests and the benches share: the console as a subprocess, test settings."""
