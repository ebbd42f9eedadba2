"""The bare-metal Cortex-M0 sources (common/: vector table, reset handler, linker script,
semihosting; robot/: the robot firmware), shipped as package data for jetgen count, firmware
and pil."""
