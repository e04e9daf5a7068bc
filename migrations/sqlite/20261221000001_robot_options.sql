-- How a robot registered at run time is driven (a Franka arm's placement
-- and force dead band, as `POST /robots` gave them): kept so that the
-- server opens it again, the same way, when it starts next. JSON; none for
-- robots without options.
ALTER TABLE robots ADD COLUMN options TEXT;
