"""What the command-line scripts share: one-line input errors, exit codes, interruption, progress bars."""
