//! vehicle_emulator
