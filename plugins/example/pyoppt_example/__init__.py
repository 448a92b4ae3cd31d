"""A template pyoppt plugin: the Tiger problem (Kaelbling, Littman & Cassandra 1998).

A tiger is behind one of two doors. Listening costs 1 and hears the tiger on the correct side
with probability 0.85; opening the tiger's door costs 100, the other door pays 10 and ends the
episode. Small enough to read in one sitting, complete enough to copy: every component kind,
both call shapes, options with descriptions.
"""
