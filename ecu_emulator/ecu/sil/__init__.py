"""SIL: the fixed-point firmware (firmware/src) built for the host (``build``), bound once through
cffi (``ffi``), configured from a ParamSet (``fw_config``), as the ECU task (``task``) and its CAN
layer (``can_layer``)."""
