# sim: see DESIGN.md
