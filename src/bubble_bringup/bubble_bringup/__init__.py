"""Bring-up of the real cell: bridges to the arm's and gripper's drivers, their safety gate."""
