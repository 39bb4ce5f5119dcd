"""Topics of the vehicle domain: rows of the topic table (see shared/topics/table.py)."""

from shared.topics.table import Topic

TOPICS: list[Topic] = []
