"""MIL: the float64 reference of the ECU, exactly the discrete algorithm the firmware runs at the
ECU period (observers, controllers, the task that chains them, and a Python twin of the
firmware's CAN layer)."""
