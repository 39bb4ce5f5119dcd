"""Topics of the sim domain: rows of the topic table (see shared/topics/table.py)."""

from shared.topics.table import Topic

TOPICS: list[Topic] = []
