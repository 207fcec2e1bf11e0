"""Files: stack files (read and write), bundled examples, measured data, atomic output writing. Imports only ssstack.model.stack."""
