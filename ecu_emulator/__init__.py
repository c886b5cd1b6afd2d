"""Virtual ECU: float reference (MIL), firmware via cffi (SIL), bench and fault injection."""
