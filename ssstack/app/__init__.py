"""The application: the command line, the HTML report, plots. Nothing below imports it."""
