//! Pages of a list that grows (sessions, a session's trials): `?limit=N`
//! for at most N, `?after=K` for those after K (an id, a trial's number);
//! the next page's address in a `Link: <…>; rel="next"` header while there
//! is one. Without `limit`, the whole list, as before.

use axum::http::{HeaderMap, HeaderValue, header};
use serde::Deserialize;

use crate::error::{ApiError, ApiResult};

/// The most a page holds.
pub const MAX_LIMIT: u32 = 1000;

/// A page of a list.
#[derive(Debug, Default, Deserialize, utoipa::IntoParams)]
#[into_params(parameter_in = Query)]
#[serde(deny_unknown_fields)]
pub struct Page {
    /// At most this many (1 to 1000); default: all.
    #[param(minimum = 1, maximum = 1000)]
    pub limit: Option<u32>,
    /// Only those after this one (its id; a trial's number).
    #[param(minimum = 0)]
    pub after: Option<i64>,
}

impl Page {
    /// The page asked for, checked.
    ///
    /// # Errors
    /// A query that does not parse, a limit out of range (422 naming it).
    pub fn of(
        q: Result<axum::extract::Query<Page>, axum::extract::rejection::QueryRejection>,
    ) -> ApiResult<Self> {
        let axum::extract::Query(page) = q.map_err(|e| ApiError::from_query(&e))?;
        if page.limit.is_some_and(|l| !(1..=MAX_LIMIT).contains(&l)) {
            return Err(ApiError::invalid("limit", format!("from 1 to {MAX_LIMIT}")));
        }
        if page.after.is_some_and(|a| a < 0) {
            return Err(ApiError::invalid("after", "0 or more"));
        }
        Ok(page)
    }

    /// This page of `items` (in the order of `key`, ascending), and the
    /// `Link` header to the next where there is one (`path`: the list's).
    pub fn cut<T>(
        &self,
        items: Vec<T>,
        key: impl Fn(&T) -> i64,
        path: &str,
    ) -> (HeaderMap, Vec<T>) {
        let mut items: Vec<T> = match self.after {
            Some(after) => items.into_iter().filter(|t| key(t) > after).collect(),
            None => items,
        };
        let mut headers = HeaderMap::new();
        if let Some(limit) = self.limit.map(|l| l as usize)
            && items.len() > limit
        {
            items.truncate(limit);
            if let Some(last) = items.last()
                && let Ok(link) = HeaderValue::from_str(&format!(
                    "<{path}?limit={limit}&after={}>; rel=\"next\"",
                    key(last)
                ))
            {
                headers.insert(header::LINK, link);
            }
        }
        (headers, items)
    }
}

#[cfg(test)]
mod tests {
    use super::Page;

    #[test]
    fn a_page_cuts_after_and_links_the_next() {
        let page = Page {
            limit: Some(2),
            after: Some(1),
        };
        let (headers, items) = page.cut(vec![1, 2, 3, 4], |n| *n, "/api/v1/sessions");
        assert_eq!(items, [2, 3]);
        assert_eq!(
            headers["link"],
            "</api/v1/sessions?limit=2&after=3>; rel=\"next\""
        );
        let (headers, items) = Page::default().cut(vec![1, 2], |n| *n, "/x");
        assert_eq!((items, headers.len()), (vec![1, 2], 0));
        let last = Page {
            limit: Some(2),
            after: Some(2),
        };
        assert!(last.cut(vec![1, 2, 3, 4], |n| *n, "/x").0.is_empty());
    }
}
