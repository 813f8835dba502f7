"""The simulated bubble-gripper cell.

Tool, membrane, table and board physics; rendered PicoFlexx depth; a node that speaks the cell
contract; sample bag generation.
"""
