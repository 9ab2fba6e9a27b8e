"""Operations of this stage; each takes a Store and a progress callback."""
