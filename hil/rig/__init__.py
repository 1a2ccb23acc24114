"""The emulated rig hardware of Fig. 5 (pressure sensor, reducing-valve driver, pump driver): models, no I/O."""
