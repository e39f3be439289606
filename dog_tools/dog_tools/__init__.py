"""Tools: MCAP bags (writer, reader, repair), the recorder, the player and the live 3D viewer."""
