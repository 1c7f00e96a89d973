"""Groot2 interoperability: BehaviorTree.CPP 4.x's monitoring protocol and its FileLogger2 ``.btlog`` format.

:mod:`protocol` holds the wire formats (request/reply headers, node status codes), :mod:`model` maps a
loaded tree onto the node UIDs and the XML Groot2 expects, :mod:`server` answers Groot2 over ZeroMQ
while a mission runs (`namo-bt run --groot2`), and :mod:`btlog` writes and reads ``.btlog`` files.
"""
