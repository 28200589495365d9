"""What people read: the results page, its renderers and tables, and the plots."""
