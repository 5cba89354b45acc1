"""The bus layer over eclipse-zenoh: sessions, key expressions, payload codec."""
