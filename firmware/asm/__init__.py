"""PIC18F452 assembly of the fixed-point routines and the gpasm/gpsim cycle-counting harness."""
