"""Float64 reference (MIL) of every observer and controller: exactly the discrete algorithm the
firmware runs at the ECU period."""
