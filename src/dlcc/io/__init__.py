"""Result folders written as a unit and read back."""
