"""The model: immutable stack objects (bodies, springs, excitations, sensors), geometry, shapes, units, errors, and the model extensions a diagnosis can add. Imports nothing else of ssstack."""
